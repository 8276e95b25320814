"""The error of the bag modules (docs/design.md §13), in one place for all of them.

:class:`BagError` is raised by :mod:`auv_bringup.bag_definitions` (a type with no definition),
:mod:`auv_bringup.bag_qos` (malformed ``offered_qos_profiles``), :mod:`auv_bringup.bag_writer` and
:mod:`auv_bringup.bag_reader` (a file that cannot be written or read).
"""

from __future__ import annotations


class BagError(ValueError):
    """A bag that cannot be written or read; the message is one line and names the file."""
