"""The detection look's frames, reduced and brightness-normalised as they are decoded (:mod:`.detect`)."""

from __future__ import annotations

import numpy as np

from ._kernels import reduce_sums_into
from .match import reduce_block

__all__ = ["LookFrames", "normalise_brightness"]


def normalise_brightness(img: np.ndarray) -> np.ndarray:
    """``img`` divided by its median brightness, times 128 (float32): flicker removed."""
    img = np.asarray(img, np.float32)
    med = float(np.median(img[::4, ::4]))
    return img * np.float32(128.0 / max(med, 1.0))


class LookFrames:
    """The detection look's frames, reduced and brightness-normalised as they are decoded.

    Frame ``i`` is ``normalise_brightness(reduce_block(luma, factor))``: for uint8 luma it
    is kept as its block sums (uint16, :func:`~._motion.reduce_sums_into`) and the factor
    ``scales[i]`` that makes them that frame, ``(float32(sums) * inv) * scales[i]`` with
    ``inv = float32(1 / factor**2)``, the same float32 arithmetic, half the memory of the
    float frames; other luma (or factors above 16, whose sums would overflow) is kept as
    the float frames themselves (``inv = scales[i] = 1``). :func:`detect_bob` takes it as
    it is.

    Parameters
    ----------
    factor:
        Reduction factor (:func:`~.match.reduce_block`).
    capacity:
        At most this many frames are added.

    Examples
    --------
    >>> look = LookFrames(2, 3)
    >>> for k in range(3):
    ...     look.add(np.full((6, 8), 50 + k, np.uint8))
    >>> look.frames.shape, float(look.frames[2, 0, 0]), look.value_range
    ((3, 3, 4), 128.0, (128.0, 128.0))
    """

    def __init__(self, factor: int, capacity: int):
        self.factor, self.capacity = int(factor), int(capacity)
        self._stack: np.ndarray | None = None
        self.scales = np.ones(self.capacity, np.float32)
        self.inv = np.float32(1.0)
        self._n = 0
        self._lo, self._hi = np.inf, -np.inf

    def add(self, luma: np.ndarray) -> None:
        """Reduce and normalise one luma frame (2-D) into the stack."""
        f = self.factor
        sums = luma.dtype == np.uint8 and luma.ndim == 2 and f <= 16
        if self._stack is None:
            h, w = luma.shape[:2]
            self._stack = np.empty((self.capacity, h // f, w // f), np.uint16 if sums else np.float32)
            self.inv = np.float32(1.0 / (f * f)) if sums else np.float32(1.0)
            self._first = luma.shape[:2]
        out = self.stack[self._n]
        if (luma.shape[0] // f, luma.shape[1] // f) != out.shape:
            raise ValueError(f"the look's frames change size: {luma.shape[:2]} after {self._first}")
        if self.stack.dtype == np.uint16:
            if not sums:
                raise ValueError("the look's frames change depth: all must be uint8 luma or none")
            scale, s_min, s_max = reduce_sums_into(luma if luma.flags.c_contiguous else np.ascontiguousarray(luma), f, out)
            self.scales[self._n] = scale
            scale = self.scales[self._n]  # float32, as the frames use it (numba returns a Python float)
            lo, hi = (np.float32(s_min) * self.inv) * scale, (np.float32(s_max) * self.inv) * scale
        else:  # another depth: the two steps as they are
            out[...] = normalise_brightness(reduce_block(luma, f))
            lo, hi = out.min(), out.max()
        self._lo, self._hi = min(self._lo, float(lo)), max(self._hi, float(hi))
        self._n += 1

    @property
    def stack(self) -> np.ndarray:
        """The reduced frames (``capacity`` of them, uint16 block sums or float32): the first ``len(self)`` are the look's."""
        if self._stack is None:
            raise ValueError("the look has no frame yet")
        return self._stack

    @stack.setter
    def stack(self, frames: np.ndarray) -> None:
        self._stack = frames

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i: int) -> np.ndarray:
        """Frame ``i`` (float32, reduced and normalised)."""
        if not -self._n <= i < self._n:
            raise IndexError(i)
        return (self.stack[i].astype(np.float32) * self.inv) * self.scales[i]

    def crop(self, i: int, y0: int, y1: int, x0: int, x1: int) -> np.ndarray:
        """``self[i][y0:y1, x0:x1]``, computed on the region only."""
        return (self.stack[i, y0:y1, x0:x1].astype(np.float32) * self.inv) * self.scales[i]

    @property
    def frames(self) -> np.ndarray:
        """The frames added so far, ``(n, h, w)`` float32."""
        if self._stack is None:
            return np.empty((0, 0, 0), np.float32)
        return (self.stack[: self._n].astype(np.float32) * self.inv) * self.scales[: self._n, None, None]

    @property
    def value_range(self) -> tuple[float, float]:
        """Smallest and largest value of the frames added."""
        return float(self._lo), float(self._hi)

    @classmethod
    def of(cls, frames) -> LookFrames:
        """Float frames (a list or an ``(n, h, w)`` array, as :func:`normalise_brightness` makes them) as they are."""
        stack = np.ascontiguousarray(frames if isinstance(frames, np.ndarray) else np.stack(frames), dtype=np.float32)
        look = cls(1, len(stack))
        look.stack, look._n = stack, len(stack)
        if len(stack):
            look._lo, look._hi = float(stack.min()), float(stack.max())
        return look
