"""apt-design: from rig logs to robust controllers and firmware for multi-target APT terminals.

Stages mirror the package layout: :mod:`apt_design.io` (logs), :mod:`apt_design.models`
(plants and model files), :mod:`apt_design.sim` (prediction, synthetic logs),
:mod:`apt_design.analysis` (margins, step metrics), and the command-line layer
:mod:`apt_design.cli`.
"""

__version__ = "0.2.0"
