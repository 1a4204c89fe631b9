"""formation: distributed leader-follower formation control of differential-drive robots.

The C++ core (predictor, controller, mark detector) is the extension module
``formation_cpp``; this package holds the simulator, the mark generator and renderer,
plotting and the ``formation`` command-line tool.
"""

__version__ = "0.1.0"
