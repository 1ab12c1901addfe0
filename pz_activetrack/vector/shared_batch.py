"""A vector env's step results in one block of shared memory, as NumPy views.

The worker processes of :mod:`pz_activetrack.vector.vector_env` write every step's frames,
rewards, end flags and infos straight into this block and the parent reads them from
it, so no image is pickled. The parent writes each step's actions into the block too, when
they are an array of the action space's kind, and per step only a few bytes cross the
pipes (:mod:`pz_activetrack.vector.worker`).
The block is a ``multiprocessing.RawArray`` handed to the workers when they start: it
needs no name, no unlinking and no resource tracker, unlike ``shared_memory``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..envs.observations import INFO_FIELDS

_ALIGN = 64  # bytes: every array starts on its own cache line
_DTYPES = {float: np.float64, int: np.int64, bool: np.bool_}  # as Gymnasium batches Python scalars


def info_dtypes(fields: dict[str, type] = INFO_FIELDS) -> tuple[tuple[str, str], ...]:
    """``(key, NumPy dtype string)`` for each info key of the env."""
    return tuple((key, np.dtype(_DTYPES[kind]).str) for key, kind in fields.items())


@dataclass(frozen=True)
class BatchViews:
    """NumPy views of the block for envs ``[start, stop)`` (all of them in the parent)."""

    obs: np.ndarray  # (n, H, W, 3) uint8: the observation to act on
    final_obs: np.ndarray  # (n, H, W, 3) uint8: the last frame of an episode that ended this step
    rewards: np.ndarray  # (n,) float64
    terminated: np.ndarray  # (n,) bool
    truncated: np.ndarray  # (n,) bool
    info: dict[str, np.ndarray]  # key -> (n,): the info going with ``obs``
    final_info: dict[str, np.ndarray]  # key -> (n,): the last step's info of an episode that ended
    actions: np.ndarray  # (n, *action shape): the actions of the step the parent asked for

    def rows(self, start: int, stop: int) -> BatchViews:
        part = slice(start, stop)
        return BatchViews(self.obs[part], self.final_obs[part], self.rewards[part], self.terminated[part],
                          self.truncated[part], {k: v[part] for k, v in self.info.items()},
                          {k: v[part] for k, v in self.final_info.items()}, self.actions[part])


@dataclass(frozen=True)
class BatchLayout:
    """Where each array of :class:`BatchViews` lies in the block."""

    num_envs: int
    obs_shape: tuple[int, ...]
    info_fields: tuple[tuple[str, str], ...]  # (key, NumPy dtype string), see info_dtypes
    action_shape: tuple[int, ...] = ()  # one env's action: () for Discrete, (2,) for the wheels' Box
    action_dtype: str = "<i8"  # int64 for Discrete; float64 for a Box (float32 and float64 actions exactly)

    def _arrays(self) -> list[tuple[str, tuple[int, ...], np.dtype]]:
        n = self.num_envs
        arrays = [("obs", (n, *self.obs_shape), np.dtype(np.uint8)),
                  ("final_obs", (n, *self.obs_shape), np.dtype(np.uint8)),
                  ("rewards", (n,), np.dtype(np.float64)),
                  ("terminated", (n,), np.dtype(np.bool_)),
                  ("truncated", (n,), np.dtype(np.bool_)),
                  ("actions", (n, *self.action_shape), np.dtype(self.action_dtype))]
        for prefix in ("info", "final_info"):
            arrays += [(f"{prefix}.{key}", (n,), np.dtype(dtype)) for key, dtype in self.info_fields]
        return arrays

    def _offsets(self) -> tuple[list[int], int]:
        offsets, end = [], 0
        for _, shape, dtype in self._arrays():
            start = -(-end // _ALIGN) * _ALIGN
            offsets.append(start)
            end = start + int(np.prod(shape)) * dtype.itemsize
        return offsets, end

    @property
    def nbytes(self) -> int:
        return self._offsets()[1]

    def allocate(self, context):
        """A zeroed shared block for this layout, from a ``multiprocessing`` context."""
        return context.RawArray("B", max(1, self.nbytes))

    def views(self, block) -> BatchViews:
        """The arrays of ``block`` (from :meth:`allocate`, here or in a worker)."""
        memory = np.frombuffer(block, dtype=np.uint8)
        offsets, _ = self._offsets()
        arrays = {}
        for (name, shape, dtype), start in zip(self._arrays(), offsets, strict=True):
            size = int(np.prod(shape)) * dtype.itemsize
            arrays[name] = memory[start:start + size].view(dtype).reshape(shape)
        keys = [key for key, _ in self.info_fields]
        return BatchViews(arrays["obs"], arrays["final_obs"], arrays["rewards"], arrays["terminated"],
                          arrays["truncated"], {k: arrays[f"info.{k}"] for k in keys},
                          {k: arrays[f"final_info.{k}"] for k in keys}, arrays["actions"])
