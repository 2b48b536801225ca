"""``imagine-phys view`` under the subcommand contract of :mod:`imagine_phys.cli` (``HELP``, ``add_arguments``,
``run``); the logic lives in :mod:`imagine_phys.record_cli`."""

from __future__ import annotations

from imagine_phys.record_cli import VIEW_HELP as HELP
from imagine_phys.record_cli import add_view_arguments as add_arguments
from imagine_phys.record_cli import run_view as run

__all__ = ["HELP", "add_arguments", "run"]
