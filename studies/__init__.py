"""Studies beside the robot: plug-ins that use decentral's runner and the learned trainers on
other tasks.

Each study is a package of its own with its own extra, its commands (``decentral.cli``
entry points) and its shipped results (``decentral.shipped`` entry points); the core and
:mod:`decentral.learned` import none of them.
"""
