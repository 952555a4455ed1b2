"""Warp launches recorded once and relaunched, for kernels a frame launches again and again.

A full ``wp.launch`` checks and packs every argument anew: on this VM 22.7 us with 8 arguments,
against 4.1 us for a recorded command's relaunch and ~1.7 us an argument set on it (Warp 1.19,
CPU device; on a GPU's host the same Python work sits in front of every launch, and a SLAM frame
made ~25 such launches, 61 % of its host time inside Warp's Python API: studies/NOTES-slam.md).
:class:`Relauncher` keeps one recorded command a (kernel, slot) and, each call, sets only the
arguments that are not the very objects (or, for numbers, the equal values) of the call before,
and the launch dimensions when they changed; the kernel then runs on the device's current
stream, as a plain launch would. Same kernel, same arguments: the same results."""

from __future__ import annotations

import numbers

from hpec.backends import import_warp

wp = import_warp()


_SCALARS = (int, float, bool)


def _same(a, b) -> bool:
    if a is b:
        return True
    t = type(a)  # numbers of one type and value (the common scalars first: no ABC check for them)
    return t is type(b) and (t in _SCALARS or isinstance(a, numbers.Number)) and a == b


class Relauncher:
    """``launch(kernel, dim, inputs, device, slot=None)`` as ``wp.launch(kernel, dim=dim,
    inputs=inputs, device=device)``, through a command recorded on the first call of each
    (kernel, device, slot); ``slot`` tells apart launches of one kernel whose arguments differ
    from call to call in a fixed pattern (e.g. the three passes of a separable transform)."""

    def __init__(self):
        self._cmds: dict = {}

    def launch(self, kernel, dim, inputs, device, slot=None) -> None:
        self.command(kernel, dim, inputs, device, slot).launch()

    def command(self, kernel, dim, inputs, device, slot=None):
        """The recorded command with these arguments set, not launched (``.launch()`` runs it;
        the next call with the same key changes it)."""
        key = (kernel.key, str(device), slot)
        dim = (int(dim),) if isinstance(dim, numbers.Integral) else tuple(int(v) for v in dim)
        got = self._cmds.get(key)
        if got is None:
            cmd = wp.launch(kernel, dim=dim, inputs=list(inputs), device=device, record_cmd=True)
            self._cmds[key] = [cmd, list(inputs), dim]
            return cmd
        cmd, last, last_dim = got
        if len(inputs) != len(last):
            raise ValueError(f"{kernel.key}: {len(inputs)} arguments, {len(last)} when recorded")
        for i, v in enumerate(inputs):
            if not _same(v, last[i]):
                cmd.set_param_at_index(i, v)
                last[i] = v
        if dim != last_dim:
            cmd.set_dim(dim)
            got[2] = dim
        return cmd

    def clear(self) -> None:
        """Drop the recorded commands (and the arrays their last arguments keep alive)."""
        self._cmds.clear()
