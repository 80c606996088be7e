"""Glue: one lock, one :class:`ViewerState`, the scene and the panels.

Every input (slider, gizmo, dropdown, checkbox, button) ends in one method here.
It computes the new state with the :class:`Planner` under a lock (viser runs
callbacks in a thread pool, possibly concurrently for several tabs), then sends
the scene and panel updates in one ``server.atomic()`` batch and flushes, so the
browser gets the arm's new pose at once instead of at the next 1/60 s window.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numpy as np
import viser

from hydm_core import Robot

from .gui import ViewerGui
from .presets import Preset
from .scene import ArmScene
from .state import Mode, Planner, TargetPose, ViewerState


class ViewerController:
    """The pose planner on one viser server. All browser tabs share this one state."""

    def __init__(self, server: viser.ViserServer, robot: Robot, presets: Sequence[Preset] = ()) -> None:
        self.server = server
        self.robot = robot
        self.planner = Planner(robot)
        self.presets = {p.name: p for p in presets}
        self._lock = threading.RLock()
        self._state = self.planner.initial()
        reach_m = robot.reach_mm / 1000.0
        server.initial_camera.position = (0.75 * reach_m, -1.05 * reach_m, 0.85 * reach_m)
        server.initial_camera.look_at = (0.3 * reach_m, 0.0, 0.4 * reach_m)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        with server.atomic():
            self.scene = ArmScene(server.scene, robot, self._state)
            self.gui = ViewerGui(server.gui, robot, presets, self, self._state)
        self.scene.on_gizmo(self._on_gizmo)

    @property
    def state(self) -> ViewerState:
        """The current state (an immutable value)."""
        return self._state

    # -------------------------------------------------------------- commit
    def _commit(self, state: ViewerState, move_gizmo: bool = True) -> ViewerState:
        """Make ``state`` current and send it: scene and panels in one atomic batch, then flush."""
        self._state = state
        with self.server.atomic():
            self.scene.show(state, move_gizmo=move_gizmo)
            self.gui.show(state)
        self.server.flush()
        return state

    # ------------------------------------------------------------- actions
    def set_target_field(self, field: str, value: float) -> ViewerState:
        """A Target slider moved (``field`` in ``TARGET_FIELDS``, [mm] or [deg])."""
        with self._lock:
            return self._commit(self.planner.set_target_field(self._state, field, value))

    def apply_target(self, target: TargetPose) -> ViewerState:
        """Go to a target pose (presets; issue 5's saved poses)."""
        with self._lock:
            return self._commit(self.planner.set_target(self._state, target))

    def apply_joints(self, joints_deg: Sequence[float]) -> ViewerState:
        """Drive the joints [deg] directly (switches to FK mode)."""
        with self._lock:
            return self._commit(self.planner.set_joints(self._state, joints_deg))

    def set_joint(self, index: int, value_deg: float) -> ViewerState:
        """A Joint slider moved. Ignored in IK mode (the sliders are read-outs there)."""
        with self._lock:
            if self._state.mode is not Mode.FK:
                return self._commit(self._state)  # put the slider back
            return self._commit(self.planner.set_joint(self._state, index, value_deg))

    def set_mode(self, mode: Mode) -> ViewerState:
        with self._lock:
            return self._commit(self.planner.set_mode(self._state, Mode(mode)))

    def select_branch(self, branch: int) -> ViewerState:
        with self._lock:
            if branch not in self._state.candidates:
                return self._commit(self._state)
            return self._commit(self.planner.select_branch(self._state, branch))

    def apply_preset(self, name: str) -> ViewerState:
        preset = self.presets.get(name)
        if preset is None:
            return self._state
        return self.apply_target(preset.target)

    def move_target_in_scene(self, position_m: Sequence[float], wxyz: Sequence[float], dragging: bool) -> ViewerState:
        """The gizmo moved to ``position_m`` [m], ``wxyz``; ``dragging`` while the drag goes on."""
        with self._lock:
            if self._state.mode is not Mode.IK:
                return self._commit(self._state)  # FK mode: the target follows the arm; snap the gizmo back
            state = self.planner.set_target_from_scene(self._state, position_m, wxyz)
            return self._commit(state, move_gizmo=not dragging)

    def set_ghosts_visible(self, visible: bool) -> None:
        with self._lock, self.server.atomic():
            self.scene.set_ghosts_visible(self._state, visible)
        self.server.flush()

    def set_frames_visible(self, visible: bool) -> None:
        with self._lock, self.server.atomic():
            self.scene.set_frames_visible(visible)
        self.server.flush()

    def set_workspace_visible(self, visible: bool) -> None:
        with self._lock:
            self.scene.set_workspace_visible(visible)
        self.server.flush()

    # ------------------------------------------------------------ callbacks
    def _on_gizmo(self, event: viser.TransformControlsEvent) -> None:
        if event.client is None:
            return
        phase = getattr(event, "phase", "update")
        # Read the handle's current pose (the latest the browser sent), not a stale event copy.
        gizmo = event.target
        self.move_target_in_scene(np.array(gizmo.position), np.array(gizmo.wxyz), dragging=phase != "end")
