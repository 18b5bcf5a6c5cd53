"""The one interface of every decision method (the baselines and the trained policy):
:class:`Method`."""

from __future__ import annotations

from typing import Any

from dualgraph.physics.decision import Decision
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline


class Method:
    """The interface of every decision method (baselines, the policy's ``PolicyMethod``, your own): a
    ``name``, ``decide(scenario, timeline)`` and ``reset(seed)``, plus the env adapters ``act`` and
    ``__call__``.

    :func:`dualgraph.evaluation.evaluate` and :func:`~dualgraph.evaluation.run_episode` need only ``decide``:
    any object with it works (duck typing); without ``reset`` nothing is re-seeded, without ``name`` the
    record's label is the class name (or the key of the ``{label: method}`` dict given to ``evaluate``).
    Subclassing :class:`Method` gives the defaults and ``act(env)``. A minimal method (every task on the
    UAV with the fastest CPU, no links, local computing)::

        from dualgraph.baselines import Method
        from dualgraph.physics.decision import Decision
        from dualgraph.physics.scenario import UavCol

        class FastestCpu(Method):
            name = "fastest_cpu"

            def decide(self, scenario, timeline=None):
                best = int(scenario.uav_array[:, UavCol.CPU_FREQ].argmax())
                pending = range(scenario.n_tasks) if timeline is None else timeline.unstarted
                assign = [best] * scenario.n_tasks if timeline is None else list(timeline.assign)
                for m in pending:
                    assign[m] = best
                return Decision(tuple(assign), (), tuple(((i, 1.0),) for i in assign))

    (``examples/custom_method.py`` runs such a method against HEFT and the shipped policy.)
    """

    name = "method"

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        """The decision (Y, A, X) for every task of ``scenario`` at ``timeline``'s epoch.

        Args:
            scenario: the instance.
            timeline: ``None`` for the t = 0 state (every task pending). Otherwise the current state of the
                episode, read only (a method must not change it; fork it for look-ahead,
                :meth:`Timeline.fork` or :func:`~dualgraph.physics.timeline.hold`): decide the pending tasks
                ``timeline.unstarted`` from the state at ``timeline.now`` (UAV positions ``timeline.pos``,
                availability ``omega_sen`` / ``omega_cmp``, known finishes) and copy the assignment of the
                started tasks from ``timeline.assign``. Their split rows are the method's to fill so that
                the decision validates under the new topology; the timeline keeps the frozen ones anyway.

        Returns:
            A :class:`~dualgraph.physics.decision.Decision` with one entry per task that validates against
            ``scenario`` (:meth:`Decision.validate`).
        """
        raise NotImplementedError

    def reset(self, seed: int | None = None) -> None:
        """Called by the evaluation before each episode with the scenario's seed; re-seeds randomised
        methods (the default does nothing)."""

    def act(self, env: Any) -> dict:
        """The env action for the current epoch of ``env`` (a ``dualgraph/UAVTaskAllocation-v0`` env)."""
        u = env.unwrapped
        return u.decision_to_action(self.decide(u.scenario, u.timeline))

    def __call__(self, obs: Any, env: Any) -> dict:
        return self.act(env)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"
