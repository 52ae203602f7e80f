"""Former home of the FEM analyses, split into fem.settings, fem.statics, fem.eigen, fem.states,
fem.observe, fem.transient and fem.ringdown (issue 9 item 7). Kept only so that branches written
against ``gyroval.fem.analyses`` still import; new code imports from ``gyroval.fem``."""

from . import *  # noqa: F401,F403
