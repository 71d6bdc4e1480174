"""The virtual rig with the controller on the emulated board (protocol version 3).

:class:`OnboardVirtualRig` is the :class:`~.virtual.VirtualRig` (plant, camera, emulator on a
pty) whose emulator runs the given controller on the board's side (the exported library,
:func:`~.emulated_controller.board_controller`) and whose link is an
:class:`~.onboard.OnboardLink`. Every on-board status the board sends tells the plant which
targets the board's controller commands, as the STATUS replies do in the host-side rig.
"""

from __future__ import annotations

from typing import Any

from softwrist.errors import DeviceError
from softwrist.hardware import codec
from softwrist.hardware.emulated_controller import BoardController
from softwrist.hardware.emulator import DeviceEmulator
from softwrist.hardware.onboard import OnboardLink
from softwrist.hardware.virtual import VirtualRig, _TappedLink

__all__ = ["OnboardVirtualRig"]


class _TappedOnboardLink(_TappedLink, OnboardLink):
    """An OnboardLink whose on-board statuses (and the safe stop's STATUS replies) drive the
    plant's motors."""

    def _tap_onboard(self, request: Any, *args: Any) -> codec.OnboardStatus:
        try:
            status: codec.OnboardStatus = request(*args)
        except DeviceError:
            self.plant.command(None, False)  # the board is gone: the drivers are off
            raise
        self.plant.command(status.targets, bool(status.flags & codec.StatusFlag.ENABLED))
        return status

    def set_mode(self, mode: codec.Mode, t: float) -> codec.OnboardStatus:
        return self._tap_onboard(super().set_mode, mode, t)

    def send_frame(self, t_exposure: float, u: Any) -> codec.OnboardStatus:
        return self._tap_onboard(super().send_frame, t_exposure, u)

    def send_segment(self, ref: Any, gamma: float) -> codec.OnboardStatus:
        return self._tap_onboard(super().send_segment, ref, gamma)

    def get_status(self) -> codec.OnboardStatus:
        return self._tap_onboard(super().get_status)


class OnboardVirtualRig(VirtualRig):
    """:class:`~.virtual.VirtualRig` with ``controller`` on the emulated board.

    Parameters
    ----------
    *args, **kwargs
        As :class:`~.virtual.VirtualRig` (``realtime`` should be True: the board keeps wall
        time).
    controller : BoardController
        The board's controller (:func:`~.emulated_controller.board_controller`).
    """

    def __init__(self, *args: Any, controller: BoardController, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        em = self.emulator
        self.emulator = DeviceEmulator(em.config, self.rng, em.faults, controller)

    def open(self) -> OnboardVirtualRig:
        """Start the emulator and open the version 3 link; returns self."""
        self.emulator.start()
        link = _TappedOnboardLink(self.emulator.port, self._link_config)
        link.plant = self.plant
        self.link = link
        link.open()
        return self
