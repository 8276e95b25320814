"""auv-launch's exit codes and its one-line error, shared by its configuration, processes and supervision.

One code per outcome, the same in every runtime (docs/design.md §12 has the table a script reads):

- 0: the mission completed (the last waypoint accepted), or the run reached a ``--max-time`` shorter than
  the scenario's (a partial run asked for);
- 1: a node failed: it died, stopped answering or left the graph, the graph did not come up, or the bag lacks
  part of the run;
- 2: bad input: the scenario, a params file, a flag (one line naming it; nothing started);
- 3: a collision: the hull touched an obstacle;
- 4: not completed: the run reached its max-time (the scenario's ``max_time``, or a ``--max-time`` not shorter)
  before the last waypoint;
- 5: infeasible: the avoidance found no track that keeps the vehicle off an obstacle (it ends the mission before
  the contact, with one line saying why: an obstacle seen too late to turn away from);
- 128 + N: interrupted by signal N: 130 SIGINT (Ctrl-C), 143 SIGTERM, 129 SIGHUP.
"""

from __future__ import annotations

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_COLLISION, EXIT_NOT_COMPLETED, EXIT_INFEASIBLE = 0, 1, 2, 3, 4, 5
EXIT_INTERRUPTED = 130  # SIGINT's; every stop signal N gives 128 + N (auv_bringup.launch_signals)


class LaunchError(Exception):
    """A run that cannot start or go on: ``str(self)`` is the one line auv-launch prints, ``code`` its exit code."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code
