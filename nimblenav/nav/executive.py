"""move_base's executive: the PLANNING / CONTROLLING / CLEARING state machine (ROS-free).

A faithful transcription of ``MoveBase::executeCycle`` and the planner thread's bookkeeping
(move_base.cpp, Noetic), driven by an explicit clock so it can be tested without ROS. The node
supplies a :class:`Backend` (robot pose, planning, control, recoveries, velocity output) and calls
:meth:`Executive.cycle` at ``controller_frequency``; a cycle returns ``None`` while the goal is
active, else ``(state, text)`` with the real result texts:

* ``SUCCEEDED`` "Goal reached." once the local planner reports the goal reached;
* ``ABORTED`` "Failed to find a valid plan. Even after executing recovery behaviors." when no
  plan came for ``planner_patience`` (or ``max_planning_retries``) and every recovery was used;
* ``ABORTED`` "Failed to find a valid control. Even after executing recovery behaviors." when
  no valid velocity came for ``controller_patience``, likewise;
* ``ABORTED`` "Robot is oscillating. Even after executing recovery behaviors." when the robot
  did not move ``oscillation_distance`` within ``oscillation_timeout`` (if > 0), likewise;
* ``ABORTED`` "Failed to pass global plan to the controller." when the controller refuses a plan.

Planning is done inside the cycle (the C++ uses a thread): in PLANNING state every cycle, and
while CONTROLLING every ``1 / planner_frequency`` s when ``planner_frequency > 0``.
"""
from __future__ import annotations

import math
from typing import List, Optional, Tuple

from nimblenav.nav.geometry import Pose2D
from nimblenav.nav.params import MoveBaseParams

PLANNING, CONTROLLING, CLEARING = "PLANNING", "CONTROLLING", "CLEARING"
PLANNING_R, CONTROLLING_R, OSCILLATION_R = "PLANNING_R", "CONTROLLING_R", "OSCILLATION_R"

TEXT_REACHED = "Goal reached."
TEXT_NO_PLAN = "Failed to find a valid plan. Even after executing recovery behaviors."
TEXT_NO_CONTROL = "Failed to find a valid control. Even after executing recovery behaviors."
TEXT_OSCILLATING = "Robot is oscillating. Even after executing recovery behaviors."
TEXT_BAD_PLAN = "Failed to pass global plan to the controller."
TEXT_INVALID_QUATERNION = "Aborting on goal because it was sent with an invalid quaternion"
TEXT_KILLED = "Aborting on the goal because the node has been killed"
TEXT_REPLACED = "This goal was canceled because another goal was received by the simple action server"


class Backend:
    """What the executive needs from the node; every method is overridden there (or in tests)."""

    def robot_pose(self) -> Optional[Pose2D]:
        """Robot pose in the global frame, or None when tf has none."""
        raise NotImplementedError

    def costmap_current(self) -> bool:
        """False when a sensor with expected_update_rate has gone stale."""
        return True

    def make_plan(self) -> Optional[object]:
        """A global plan to the current goal, or None."""
        raise NotImplementedError

    def set_plan(self, plan: object) -> bool:
        """Hand a plan to the local planner; False if it refuses."""
        raise NotImplementedError

    def goal_reached(self) -> bool:
        raise NotImplementedError

    def compute_velocity(self) -> Optional[Tuple[float, float]]:
        """A valid ``(vx, vth)`` or None."""
        raise NotImplementedError

    def publish_velocity(self, vx: float, vth: float) -> None:
        raise NotImplementedError

    def run_recovery(self, index: int, name: str) -> None:
        """Run recovery behaviour ``index`` to its end (blocking, as in the C++)."""
        raise NotImplementedError

    def feedback(self, pose: Pose2D) -> None:
        """Publish the action feedback (current base position)."""

    def log(self, level: str, text: str) -> None:
        """Log a line (levels: debug, info, warn, error)."""


class Executive:
    """The state machine for one goal at a time; reset with :meth:`new_goal`."""

    def __init__(self, params: MoveBaseParams, backend: Backend, recovery_names: List[str]) -> None:
        self.p = params
        self.backend = backend
        self.recovery_names = list(recovery_names)
        self.state = PLANNING
        self.trigger = PLANNING_R
        self.recovery_index = 0
        self.last_valid_plan = 0.0
        self.last_valid_control = 0.0
        self.last_oscillation_reset = 0.0
        self.last_plan_time = -math.inf
        self.planning_retries = 0
        self.oscillation_pose: Optional[Pose2D] = None

    def new_goal(self, now: float) -> None:
        """A goal was accepted (executeCb start, or a preempting goal): fresh timers, planning state."""
        self.state = PLANNING
        self.recovery_index = 0
        self.trigger = PLANNING_R
        self.last_valid_plan = self.last_valid_control = self.last_oscillation_reset = now
        self.planning_retries = 0
        self.last_plan_time = -math.inf

    def map_changed(self) -> None:
        """A new static map arrived: make the next cycle's planning run at once.

        With ``planner_frequency > 0`` move_base replans periodically against the global costmap,
        which already holds the new map; this only moves that replanning to the next cycle
        instead of up to ``1 / planner_frequency`` later. With ``planner_frequency <= 0`` the
        real planner thread sleeps while controlling, so nothing changes (as in move_base.cpp).
        A replan that fails while controlling keeps the old plan, as in the C++; a goal the
        new map makes unreachable is then aborted once the controller gives up and the
        planner's patience and the recoveries are spent (the usual failure texts).
        """
        self.last_plan_time = -math.inf

    def reset(self) -> None:
        """resetState: back to planning, zero velocity."""
        self.state = PLANNING
        self.recovery_index = 0
        self.trigger = PLANNING_R
        self.backend.publish_velocity(0.0, 0.0)

    def _plan_step(self, now: float) -> Optional[Tuple[str, str]]:
        """The planner thread's work for this cycle (see module docstring)."""
        p = self.p
        replan_due = p.planner_frequency > 0 and now - self.last_plan_time >= 1.0 / p.planner_frequency
        wanted = self.state == PLANNING or (self.state == CONTROLLING and replan_due)
        if not wanted:
            return None
        self.last_plan_time = now
        plan = self.backend.make_plan()
        if plan is not None:
            self.last_valid_plan = now
            self.planning_retries = 0
            if not self.backend.set_plan(plan):
                self.backend.log("error", "Failed to pass global plan to the controller, aborting.")
                self.reset()
                return "ABORTED", TEXT_BAD_PLAN
            if self.trigger == PLANNING_R:
                self.recovery_index = 0
            self.state = CONTROLLING
        elif self.state == PLANNING:
            self.planning_retries += 1
            attempt_end = self.last_valid_plan + p.planner_patience
            retries_out = p.max_planning_retries >= 0 and self.planning_retries > p.max_planning_retries
            if now > attempt_end or retries_out:
                self.state = CLEARING
                self.backend.publish_velocity(0.0, 0.0)
                self.trigger = PLANNING_R
        return None

    def cycle(self, now: float) -> Optional[Tuple[str, str]]:
        """One executeCycle; returns the terminal ``(state, text)`` or None while active."""
        pose = self.backend.robot_pose()
        if pose is not None:
            self._track_oscillation(pose, now)
        if not self.backend.costmap_current():
            self.backend.log("warn", "Sensor data is out of date, we're not going to allow commanding of the base "
                                     "for safety")
            self.backend.publish_velocity(0.0, 0.0)
            return None

        outcome = self._plan_step(now)
        if outcome is not None:
            return outcome

        if self.state == PLANNING:
            return None
        if self.state == CONTROLLING:
            return self._control_step(now)
        return self._clear_step(now)

    def _track_oscillation(self, pose: Pose2D, now: float) -> None:
        """Publish feedback; restart the oscillation clock once the robot moved ``oscillation_distance``."""
        self.backend.feedback(pose)
        ref = self.oscillation_pose
        if ref is None or math.hypot(pose[0] - ref[0], pose[1] - ref[1]) >= self.p.oscillation_distance:
            self.last_oscillation_reset = now
            self.oscillation_pose = pose
            if self.trigger == OSCILLATION_R:
                self.recovery_index = 0

    def _control_step(self, now: float) -> Optional[Tuple[str, str]]:
        """CONTROLLING state: goal check, oscillation check, then one velocity command."""
        p = self.p
        if self.backend.goal_reached():
            self.reset()
            return "SUCCEEDED", TEXT_REACHED
        if p.oscillation_timeout > 0.0 and self.last_oscillation_reset + p.oscillation_timeout < now:
            self.backend.publish_velocity(0.0, 0.0)
            self.state = CLEARING
            self.trigger = OSCILLATION_R
        cmd = self.backend.compute_velocity()
        if cmd is not None:
            self.last_valid_control = now
            self.backend.publish_velocity(cmd[0], cmd[1])
            if self.trigger == CONTROLLING_R:
                self.recovery_index = 0
        elif now > self.last_valid_control + p.controller_patience:
            self.backend.publish_velocity(0.0, 0.0)
            self.state = CLEARING
            self.trigger = CONTROLLING_R
        else:
            # no valid command yet: replan (the C++ moves to PLANNING with a fresh planner patience)
            self.last_valid_plan = now
            self.planning_retries = 0
            self.state = PLANNING
            self.backend.publish_velocity(0.0, 0.0)
        return None

    def _clear_step(self, now: float) -> Optional[Tuple[str, str]]:
        """CLEARING state: run the next recovery behaviour, or abort once they are all used."""
        if self.p.recovery_behavior_enabled and self.recovery_index < len(self.recovery_names):
            self._run_next_recovery(now)
            return None
        return self._abort_after_recoveries()

    def _run_next_recovery(self, now: float) -> None:
        """Run recovery ``recovery_index``, then plan again with fresh timers."""
        self.backend.log("debug", f"Executing behavior {self.recovery_index + 1} of {len(self.recovery_names)}")
        self.backend.run_recovery(self.recovery_index, self.recovery_names[self.recovery_index])
        self.last_oscillation_reset = self.clock_after_recovery(now)
        self.last_valid_plan = self.last_oscillation_reset
        self.planning_retries = 0
        self.state = PLANNING
        self.recovery_index += 1

    def _abort_after_recoveries(self) -> Tuple[str, str]:
        """Every recovery was used: log why, reset, and return the ABORTED result for the trigger."""
        texts = {CONTROLLING_R: ("Aborting because a valid control could not be found. Even after executing all "
                                 "recovery behaviors", TEXT_NO_CONTROL),
                 PLANNING_R: ("Aborting because a valid plan could not be found. Even after executing all recovery "
                              "behaviors", TEXT_NO_PLAN),
                 OSCILLATION_R: ("Aborting because the robot appears to be oscillating over and over. Even after "
                                 "executing all recovery behaviors", TEXT_OSCILLATING)}
        log_text, text = texts[self.trigger]
        self.backend.log("error", log_text)
        self.reset()
        return "ABORTED", text

    def clock_after_recovery(self, now: float) -> float:
        """The time after a (blocking) recovery; the node overrides it with its clock."""
        return getattr(self.backend, "now", lambda: now)()
